"""The blendcore extension for Blender 4.2+ (the root module of the extension zip that
scripts/build_blender_extension.py builds).

The add-on itself is :mod:`blendcore.blender`, inside the blendcore wheel that the zip bundles
(with the wheels of the dependencies Blender lacks); Blender installs those wheels into its
extensions' site-packages when the extension is installed, so this module only forwards
``register`` and ``unregister`` to it.
"""


def register():
    from blendcore.blender import register as register_addon

    register_addon()


def unregister():
    from blendcore.blender import unregister as unregister_addon

    unregister_addon()
