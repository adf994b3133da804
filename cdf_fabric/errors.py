"""Exception tree of the fabric.

Each error also inherits the closest builtin so callers that only know the
builtins still catch it (the pattern of python-can's exceptions module).
"""

import importlib


class FabricError(Exception):
    """Base of every error raised by this project."""


class ConfigError(FabricError, ValueError):
    """A configuration value is missing, malformed or out of range."""


class FabricConnectError(FabricError, ConnectionError):
    """A Zenoh session could not be opened or could not reach its router."""


class MessageError(FabricError, ValueError):
    """A payload failed to decode or validate against its schema.

    `reason` is a short, stable token (used as the drop-counter name);
    the message text says what exactly was wrong.
    """

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


class DeviceError(FabricError, OSError):
    """A device (serial port, bus) failed to open or to answer."""


class DeviceTimeout(DeviceError, TimeoutError):
    """A device did not answer within its timeout."""


class MissingExtra(DeviceError):
    """A hardware source's optional Python module is not installed (see `import_extra`)."""


def import_extra(module: str, needed_by: str, extra: str, see: str = ""):
    """Import an optional hardware module; MissingExtra naming the pip extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtra(f"{needed_by} needs the `{module}` module: pip install 'cdf-teleop[{extra}]'"
                           + (f" ({see})" if see else "")) from exc
