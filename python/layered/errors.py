"""The exception every failed library call raises."""

from . import _lib


class LayeredError(Exception):
    """A call into liblayered failed.

    Attributes: ``status`` (the LayeredStatus number), ``status_name`` (e.g.
    ``"INVALID_DIRECTION"``), ``layer`` (index of the offending layer, or None), ``field`` (name
    of the offending field or argument, or None), ``line`` and ``column`` (1-based position in
    a JSON document, or None), ``row`` (the lowest failed row of a batch call, or None) and
    ``message`` (the library's text)."""

    def __init__(self, status, message, layer=None, field=None, line=None, column=None,
                 row=None):
        self.status = int(status)
        names = _lib.STATUS_NAMES
        self.status_name = names[self.status] if self.status < len(names) else f"#{status}"
        self.message = message
        self.layer, self.field, self.line, self.column, self.row = layer, field, line, column, row
        super().__init__(f"{self.status_name}: {message}")

    @classmethod
    def from_c(cls, status, err, row=None):
        """From a status and the `LayeredError` struct the call filled (or None)."""
        if err is None or err.status != status:
            text = _lib.lib.layered_status_str(status).decode()
            return cls(status, f"row {row}: {text}" if row is not None else text, row=row)
        return cls(
            status,
            err.message.decode(errors="replace"),
            layer=err.layer if err.layer >= 0 else None,
            field=err.field.decode() if err.field else None,
            line=err.line or None,
            column=err.column or None,
            row=row,
        )
