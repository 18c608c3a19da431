"""The simulation: scenario files, the MuJoCo scene (scene) and world (world, a leaf with named
accessors, and memo, the control steps it remembers), the stepper that owns the 200 Hz physics
step (stepper: the robot's setpoints and the pedestrian model's state in, handover and contacts
out), what people see of the giver (appearance), the handover rule, the emulated people tracker
and one trial end to end. It may import core, robot, pedestrians, control and analysis (the
coder runs on a trial's recording); never the studies, the env or the CLI."""
