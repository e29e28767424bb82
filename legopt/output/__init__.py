"""Every file legopt writes, and how: staged and moved in at once; reports, figures, parameter sets."""
