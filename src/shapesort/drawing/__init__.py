"""How the env is drawn: ``scene`` describes a frame as plain data, ``rendering`` draws it with pygame
(imported only when a frame is drawn), and ``pixels`` draws the pixel observations with numpy.
"""
