# A longer and heavier extension tube than link-10cm: 20 cm, 1.2 kg.
kind: link
description: Extension link, 20 cm, 1.2 kg.
length: 0.20
mass: 1.2
radius: 0.04
