"""Latent-space controllers: closed-loop walking (``walking``), open-loop reaching (``reaching``),
replay of logged runs (``replay``) and the run logs they write (``runlog``)."""
