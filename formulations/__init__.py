"""The shipped formulations (TOML package data; ``mpctrack list`` shows them)."""
