"""Jobs launched by recipes (``topovln run RECIPE``); each module registers one or more."""
