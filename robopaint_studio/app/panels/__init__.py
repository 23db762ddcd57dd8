"""The workstation's GUI panels: each ``build_*`` adds its controls to a viser GUI and returns their handles
(viser style); callbacks only call into the :class:`~robopaint_studio.app.workstation.Workstation`."""
