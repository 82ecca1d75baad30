"""Values every package shares: typed parameters and their one YAML loader, value types,
frame conversions (ENU/FLU against NED/FRD) and time histories. Imports nothing else of ours."""
