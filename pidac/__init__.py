"""pidac: PID + digital acceleration control with online identification for robot arms."""
__version__ = "0.1.0"
