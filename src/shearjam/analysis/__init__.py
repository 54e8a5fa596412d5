"""Analysis: the paper's exponents (``theory``), scaling collapse and its fits (``collapse``),
the viscosity and omega fits of a store's table (``fits``), figures (``plots``) and
configuration pictures (``snapshot``)."""
