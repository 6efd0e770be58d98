# Example configs are data; tests run them.
