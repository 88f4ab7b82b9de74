"""Shared LLM tools below induction and the baselines: client, cache, text encoding, transcripts."""
