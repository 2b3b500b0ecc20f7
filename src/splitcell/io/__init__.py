"""Output writers for splitcell runs.

The submodules are imported explicitly so that ``import splitcell.io`` never pulls in
their heavy optional dependencies:

* :mod:`splitcell.io.vtk` -- :class:`~splitcell.io.vtk.VTKWriter`, ParaView ``.pvd``/``.vtp``
  time series of particles and wall meshes (needs pyvista at construction time).
* :mod:`splitcell.io.hdf5` -- :class:`~splitcell.io.hdf5.HDF5Writer` and
  :func:`~splitcell.io.hdf5.read_series`, one HDF5 file per run with static data,
  provenance and scalar time series (needs h5py).
"""
