"""Readers and writers: images, volumes, meshes."""
