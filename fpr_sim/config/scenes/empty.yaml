# Nothing for the tool to touch: the plant has no contact at all (the default without --scene).
scene: {}
