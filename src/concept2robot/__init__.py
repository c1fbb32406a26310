"""concept2robot: learning manipulation concepts from instructions and demonstration videos."""
__version__ = "0.1.0"
