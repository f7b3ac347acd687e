# Simulated Jaco2 7-DOF preference data shipped in datasets/jaco7_sim.
path: ${paths.datasets}/jaco7_sim
robot: jaco7              # must match the dataset's metadata.yaml
