# An extension tube: 10 cm, 0.6 kg (an aluminium tube of 8 cm diameter with its flanges).
kind: link
description: Extension link, 10 cm, 0.6 kg.
length: 0.10
mass: 0.6
radius: 0.04
