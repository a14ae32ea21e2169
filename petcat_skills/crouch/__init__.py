"""The learned ``crouch`` skill: training env, SB3 PPO training helpers, TorchScript export."""
