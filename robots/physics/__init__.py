"""Physics validation of grasps: a MuJoCo world built from the project's own sources (the URDF,
glovebox.toml, objects.toml), the Robotiq 3-Finger as an underactuated hand, the physics arm behind the robot contract
(physics_arm.py) and the isolated grasp trial of the physics tests. Plain library code: no Zenoh, no nodes."""
