name: payload
description: A 0.5-1.5 kg payload on the hand (the controller does not know).
faults:
  - type: payload
    params: {mass: 1.0}
    randomize: {mass: [0.5, 1.5]}
