"""Training loops (encoder, policy), checkpoints and schedules."""
