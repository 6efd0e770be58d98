"""The rows of the bad-input suite (cases_*.py) and what they build their files from."""
