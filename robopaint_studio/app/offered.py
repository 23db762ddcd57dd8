"""A client may choose only among the choices the server offered it.

viser applies whatever a client sends for an input (``GuiUpdateMessage``): any value, even new ``options``
for a dropdown, which it then shows to every other client. The page never does that, but anything that can
reach the websocket can; the Arm dropdown once took ``/etc/passwd`` and the server parsed it as a robot.
A :class:`Choice` wraps a dropdown or button group and keeps, on the server, the options it offered and the
last value chosen among them: its ``value`` is always one of them, its callbacks run only for one of them,
and anything else is put back as it was and reported.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import viser

__all__ = ["Choice"]

ChoiceHandle = viser.GuiDropdownHandle[Any] | viser.GuiButtonGroupHandle


class Choice:
    """``handle`` (a dropdown or a button group) whose :attr:`value` is always one of the :attr:`options`
    the server gave it. ``on_refused(message)`` hears of every value refused. Other attributes (``label``,
    ``visible``, ``disabled``, ...) are the handle's."""

    def __init__(self, handle: ChoiceHandle, *, on_refused: Callable[[str], Any]) -> None:
        self.handle = handle
        self._on_refused = on_refused
        self._offered: tuple[str, ...] = tuple(handle.options)
        self._value: str = str(handle.value)
        self._callbacks: list[Callable[[viser.GuiEvent[Any]], Any]] = []
        self._restoring = False  # putting a refused value back: its own callback is not a choice
        if isinstance(handle, viser.GuiButtonGroupHandle):
            handle.on_click(self._changed)
        else:
            handle.on_update(self._changed)

    @property
    def value(self) -> str:
        """The last value chosen among the options offered (never one only a client sent)."""
        return self._value

    @value.setter
    def value(self, value: str) -> None:
        if value not in self._offered:
            raise ValueError(f"{self.handle.label}: {value!r} is not one of the options offered")
        self._value = value
        if self.handle.value != value or isinstance(self.handle, viser.GuiButtonGroupHandle):
            # a button group's value set is a press, even of the same button; viser's ``value`` setter is not
            # next to its getter, so mypy takes it as read-only
            self.handle.value = value  # type: ignore[misc]

    @property
    def options(self) -> tuple[str, ...]:
        return self._offered

    @options.setter
    def options(self, options: Sequence[str]) -> None:
        self._offered = tuple(options)
        if tuple(self.handle.options) != self._offered:
            self.handle.options = self._offered  # viser moves the value to the first option when it left
        if self._value not in self._offered:
            self._value = self._offered[0] if self._offered else ""
        if self.handle.value != self._value:
            # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
            self.handle.value = self._value  # type: ignore[misc]

    def on_update(self, fn: Callable[[viser.GuiEvent[Any]], Any]) -> Callable[[viser.GuiEvent[Any]], Any]:
        """Call ``fn(event)`` when a client chooses one of the options offered."""
        self._callbacks.append(fn)
        return fn

    on_click = on_update

    def __getattr__(self, name: str) -> Any:
        return getattr(self.handle, name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name in ("value", "options") or name == "handle" or name.startswith("_"):
            object.__setattr__(self, name, value)
        else:  # label, visible, disabled, ...: the handle's
            setattr(self.handle, name, value)

    def _changed(self, event: viser.GuiEvent[Any]) -> None:
        if self._restoring:
            return
        handle, value = self.handle, self.handle.value
        from_client = event.client is not None  # viser also calls back, without a client, for a server-side set
        if not isinstance(value, str) or value not in self._offered:
            if from_client:
                self._restore()
                self._on_refused(f"{handle.label}: refused {repr(value)[:80]}, which is not one of the options offered")
            return
        self._value = value
        for fn in self._callbacks:
            fn(event)

    def _restore(self) -> None:
        self._restoring = True
        try:
            if tuple(self.handle.options) != self._offered:
                self.handle.options = self._offered
            if self.handle.value != self._value:
                # viser's ``value`` setter is not next to its getter, so mypy takes it as read-only
                self.handle.value = self._value  # type: ignore[misc]
        finally:
            self._restoring = False
