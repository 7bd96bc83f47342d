"""tether simulator process: Box2D world, drive, sensing, reward and scenarios (no torch)."""
