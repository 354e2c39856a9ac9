"""pneutune: self-tuning control of pneumatic servo actuators.

Rooms (see ARCHITECTURE.md): `rig` (physics twin), `control` (controllers, valve map,
RLS), `ident` (batch identification), `experiments` (one module per paper figure),
`report` (plots, HTML), `runtime` (real-time loop, backends, supervisor), and the C99
core in `embedded/` with its binding `pneutune.embedded`.
"""

__version__ = "0.1.0"
