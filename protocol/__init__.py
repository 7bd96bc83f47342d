"""tether: the wire protocol shared by the simulator and the learner (no Box2D, no torch)."""
