"""Test-session set-up that keeps the suite independent of the environment it is started in.

The CLI tests read what rich prints. Rich takes colour and terminal behaviour from the environment
(``FORCE_COLOR``, ``TTY_COMPATIBLE``, ``TTY_INTERACTIVE``): inherited from a CI runner or a
developer's shell, they add escape codes (colours, cursor show/hide from progress bars) around the
lines the tests compare. They are cleared here, before any test module imports the CLI's consoles.
"""

from __future__ import annotations

import os

for _name in ("FORCE_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE"):
    os.environ.pop(_name, None)
