"""Robot and ladder models: the HRP-2 MJCF (shared by MuJoCo and pinocchio) and the ladder generator."""
