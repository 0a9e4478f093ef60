"""Diagnostics: where the errors come from (the learned cloud's symmetry, what the crops allow,
the pose error's parts, the surface points' bias, the mask head's wrong pixels). Several read the
CAD model, for evaluation only."""
