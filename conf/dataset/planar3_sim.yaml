# Simulated planar 3-DOF preference data shipped in datasets/planar3_sim.
path: ${paths.datasets}/planar3_sim
robot: planar3            # must match the dataset's metadata.yaml
