"""Reports and pictures: Markdown helpers and the environment footer (``markdown``), matplotlib plots (``plots``),
pyvista renders (``render``), the helper processes that draw while a run integrates (``painter``), and the
reports of each kind of case (``static``, ``dynamics``, ``chain``, ``lattice``). matplotlib and pyvista are
imported by the functions that draw."""
