"""Real-data cases: preparation, configuration and scoring of recorded drives."""
