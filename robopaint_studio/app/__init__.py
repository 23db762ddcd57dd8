"""The review workstation: the viser 3D scene (:mod:`.scene`); GUI panels live beside it."""
