"""`python -m jaxmarl_pe.render`: see `jaxmarl_pe.render.cli`."""
from jaxmarl_pe.render.cli import main

raise SystemExit(main())
