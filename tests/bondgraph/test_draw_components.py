"""Drawings of composite models: instances as clusters, moduli, modulating signals."""

import bondgraph.library as library
from bondgraph import GY, MR, BondGraph, De, I, OneJunction, Se, ZeroJunction
from bondgraph.draw import to_dot


def test_instances_are_clusters_labelled_with_instance_and_part():
    bg = BondGraph("m")
    bg.add(Se("F"))
    bg.add_instance("sd1", library.load("mechanical/spring_damper"))
    bg.connect("F", "sd1.a")
    text = to_dot(bg)
    start = text.index('subgraph "cluster_sd1" {')
    cluster = text[start:text.index("}", start)]
    assert 'label="sd1: spring_damper"' in cluster
    # the inner elements are inside, with their inner names; the port is marked
    assert '"sd1__spring" [label="C:spring"' in cluster
    assert 'xlabel="Z (sd1.a, sd1.b)"' in cluster
    assert '"F" [' not in cluster


def test_nested_instances_are_nested_clusters():
    suspension = BondGraph("suspension")
    suspension.add(OneJunction("wheel"), I("mw"))
    suspension.add_instance("tyre", library.load("mechanical/spring_damper"))
    suspension.connect("wheel", "mw")
    suspension.connect("wheel", "tyre.a")
    suspension.add_port("hub", "wheel")
    car = BondGraph("car")
    car.add(Se("F"))
    car.add_instance("front", suspension)
    car.connect("F", "front.hub")
    text = to_dot(car)
    outer = text.index('subgraph "cluster_front" {')
    inner = text.index('subgraph "cluster_front__tyre" {')
    assert outer < inner and 'label="tyre: spring_damper"' in text
    assert '"front__tyre__spring" [label="C:spring"' in text


def test_moduli_are_shown_and_signals_drawn_as_arrows():
    bg = BondGraph("m")
    bg.add(Se("V"), OneJunction("Je"), GY("motor", parameter="Km"), OneJunction("Jm"), I("J"),
           ZeroJunction("Z"), De("P"), MR("valve", law="f = u*P*sqrt(e)", inputs=["P"]))
    text = to_dot(bg)
    assert '"motor" [label="GY:Km", tooltip="GY motor", xlabel="motor"]' in text
    assert '"P" -> "valve" [dir="forward", arrowhead="normal", arrowtail="none", style="dashed"' in text
