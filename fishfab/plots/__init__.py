"""Every matplotlib figure of fishfab, one module per topic; the only package that imports matplotlib."""
