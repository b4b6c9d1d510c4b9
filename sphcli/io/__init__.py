"""Output writers and readers. The only package that imports h5py."""
