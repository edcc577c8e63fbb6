"""Template of a pdsr robot driver package (docs/driver-contract.md)."""
