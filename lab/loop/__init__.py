"""Algorithm 1: what a run is (`specs`), the skills it composes (`sources`), the user's
preferences (`preferences`), the truth about a weight (`truth`), many runs advanced together
(`runs`), their final numbers (`results`), and the paper's sweep (`sweep`)."""
