"""The controller's three modes, by number (the ``mode`` input of ``docs/interface.md``)."""

GAP_LENGTH, ZERO_POWER, SEMI_ZERO_POWER = 0, 1, 2

#: Mode number -> name.
MODES = {GAP_LENGTH: "gap-length", ZERO_POWER: "zero-power", SEMI_ZERO_POWER: "semi-zero-power"}
