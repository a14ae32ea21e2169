"""The walk skill's training side: env, teacher wrapper, DAgger distillation, RL fine-tune,
export. Nothing here is imported at run time by the skill executor except through the
exported TorchScript file (models/walk.pt)."""
