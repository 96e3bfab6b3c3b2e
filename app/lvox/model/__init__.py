"""The app's model: the session (scene, transfer function, render settings), its undo history, the
slice geometry and window/level of CT viewing, and renders running in the background. It never
imports Qt; ``lvox.gui`` watches it through :class:`~lvox.model.events.Event` callbacks.

Examples
--------
>>> from lvox.model.session import Session
>>> Session().render.integrator
'pcbex'
"""
