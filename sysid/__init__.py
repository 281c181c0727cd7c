"""System identification of the leg's plant from its own deploy logs (``vllsa sysid``, docs/sysid.md)."""
