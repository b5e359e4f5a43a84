servolink: 1
rate: 0.1
blocks:
  count:
    type: Counter
    params: {mode: free_running,
             bits: 40}
  show: {type: Print}
links:
  - count.count -> show.u
