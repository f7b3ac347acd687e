# No logger: metrics.json and the checkpoint are still written.
