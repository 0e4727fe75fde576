"""Tables I and II, claim verdicts and figures from a store's finished runs."""
