"""tether learner server: policies, replay memory, training, checkpoints (no Box2D)."""
