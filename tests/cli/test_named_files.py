"""Files a report or certificate names are opened only under --root (issue 23.11)."""

import json
import shutil

from support import REPO, cli

REPAIRED = REPO / "trees/examples/handbuilt_repaired.json"


def _certify(tmp_path, capsys):
    trees, certs = tmp_path / "trees", tmp_path / "certs"
    trees.mkdir()
    certs.mkdir()
    shutil.copy(REPAIRED, trees / "t.json")
    cert = certs / "c.json"
    code, out, err = cli(capsys, "check", trees / "t.json", "--certificate", cert)
    assert code == 0, out + err
    return trees / "t.json", cert


def test_a_tree_path_outside_the_certificates_folder_needs_root(tmp_path, capsys):
    tree, cert = _certify(tmp_path, capsys)
    code, _, err = cli(capsys, "verify-certificate", cert)
    assert code == 2 and "outside the folders it may name" in err and "--root" in err
    assert err.count("\n") == 1
    code, out, err = cli(capsys, "verify-certificate", cert, "--root", tree.parent)
    assert code == 0, out + err
    # A tree the user names is theirs: no --root needed.
    assert cli(capsys, "verify-certificate", cert, tree)[0] == 0


def test_a_spec_path_edited_to_point_elsewhere_is_refused(tmp_path, capsys):
    tree, cert = _certify(tmp_path, capsys)
    secret = tmp_path / "secret.toml"
    secret.write_text('name = "x"\n')
    doc = json.loads(cert.read_text())
    # As a project spec (a shipped one is found by name, its recorded path never opened).
    doc["trees"][0]["specs"][0].update(path=str(secret), shipped=False)
    cert.write_text(json.dumps(doc))
    code, _, err = cli(capsys, "verify-certificate", cert, tree)
    assert code == 2 and "secret.toml" in err and "outside the folders" in err


def test_a_symlink_inside_the_root_pointing_out_is_refused(tmp_path, capsys):
    tree, cert = _certify(tmp_path, capsys)
    link = cert.parent / "t.json"
    link.symlink_to(tree)
    doc = json.loads(cert.read_text())
    doc["trees"][0]["path"] = str(link)
    cert.write_text(json.dumps(doc))
    code, _, err = cli(capsys, "verify-certificate", cert)
    assert code == 2 and "outside the folders" in err
