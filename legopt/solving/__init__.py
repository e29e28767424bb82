"""Numbers from problems: evaluation and sweeps, the NLP transcription, IPOPT, solutions and their verification."""
