"""One module per command: ``cmd_<name>(args) -> exit code``."""
