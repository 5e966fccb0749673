"""Algorithm 1: what a run is (`specs`), the skills it composes (`sources`), the user's
preferences (`preferences`), the truth about a weight (`truth`), many runs advanced together
(`runs`), their final numbers (`results`), the paper's grid (`paper`), a sweep's groups
(`sweep`) and their executors (`executors`, `ray_executor`), and the plain reference loop
(`reference`)."""
