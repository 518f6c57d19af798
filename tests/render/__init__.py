"""Tests of reliefkit.render (a package so that basenames such as test_render.py may repeat elsewhere)."""
