name: delays
description: Actions arrive 2 steps late and observations are 1 step old.
faults:
  - type: action_delay
    params: {steps: 2}
  - type: observation_delay
    params: {steps: 1}
