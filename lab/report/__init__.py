"""What runs found, offline: the one results table (`table`) and the paper's figures
(`figures`), from runs in memory or read back from their recordings."""
