"""Training scripts (PPO with expert demonstrations)."""
