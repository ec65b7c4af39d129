solver: {dt_s: 1e-5}
---
solver: {dt_s: 2e-5}
