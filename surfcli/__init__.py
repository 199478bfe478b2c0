"""surfcli: render surfaces into image files."""
__version__ = "0.1.0"
