# The compiled module's stub: its calls are those of the package (softankle/__init__.pyi), which type-checks them.
from typing import Any

def __getattr__(name: str) -> Any: ...
